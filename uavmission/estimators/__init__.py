"""Gaussian-mixture Bayes filter (:mod:`.gm_filter`) and mixture reduction (:mod:`.reduction`).

This package's ``__init__`` holds only plain constants shared with the mission model
(``uavmission.config.target``), so importing them costs nothing.
"""

# Mass q of a not-seen cell Gaussian inside the cell's inscribed circle (3.33), the single
# source of the default of both :class:`.gm_filter.NotSeenModel` and the mission's
# ``target.not_seen.inscribed_mass``. The thesis (3.5.1) writes "0.4 %"; we read it as 0.4:
# with 0.004 the cell Gaussians are ~11 cells wide, the footprint's hole is a 0.5 % dent and
# negative information is almost lost (tests/estimators show both).
DEFAULT_INSCRIBED_MASS = 0.4
