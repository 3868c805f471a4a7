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

# Angular sectors of the not-seen children's inner band (r to 2 max(r, s) from the sensor),
# the default of :class:`.gm_filter.NotSeenModel` and ``target.not_seen.sectors``.
DEFAULT_NOT_SEEN_SECTORS = 8

# Side of a not-seen grid cell in footprint radii when ``target.not_seen.cell_size`` is not
# given (the thesis, 3.5.1, uses 1: its 4 left-out cells take 4 m² of flat level against
# the disc's π m²). The default of :class:`.gm_filter.NotSeenModel` and of the mission.
DEFAULT_NOT_SEEN_CELL_RADII = 0.5
