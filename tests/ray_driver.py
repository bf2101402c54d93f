"""A job runner on a local Ray cluster, as a command: `python tests/ray_driver.py LOG JOBS`.
Its tasks (`SlowSquares`) import from here, so Ray's workers find them on the driver's path."""

import sys
import time

from ge_drake.core.jobs import ResultLog, run_jobs


class SlowSquares:
    """Job k: k squared after a short sleep (the driver is killed while jobs are in flight);
    job 3 raises."""

    identity = "slow-squares"

    def setup(self) -> None:
        pass

    def run(self, job: int) -> int:
        time.sleep(0.5)
        if job == 3:
            raise ValueError("three is not allowed")
        return job * job


if __name__ == "__main__":
    run_jobs(SlowSquares(), range(int(sys.argv[2])), ResultLog(sys.argv[1]), workers=2, ray_address="local")
