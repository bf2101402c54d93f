"""The simulator: the Drake station and what happens in it.

Owns the station's diagram (`station/`), its command sources (`controllers`), rolling
resistance (`rolling_resistance`), sleeping blocks (`sleeping_blocks`), the model files it
loads (`model_files`), carrying out a decision (`execution`), judging what it did
(`grasp_judge`, `outcomes`), a D415-class camera's faults (`camera_noise`), rendering the
camera into an `Observation` (`observe`), the
closed loop of an episode (`episode`), Meshcat recordings (`recording`) and the simulator's
truth as a model-check scene (`truth`: for judging, labelling and named oracles).

May import: `core`, `perception`, `planning`.
"""
