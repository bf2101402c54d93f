"""Learning: data for the evaluators and their training.

Owns the labels of an executed action (`labels`), the data collection (`collection`), the
dataset on disk and its observation cache (`dataset`, which imports no torch: the collector and
the cache start without it), the samples as torch reads them (`samples`) and training
(`training`).

May import: `core`, `perception`, `planning`, `sim`, `study` (its statistics).
"""
