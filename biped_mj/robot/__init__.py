"""The robots: the paper's analytic model, its bridge to MuJoCo, and the MJCF generated from the
parameter table (``biped_mj.params``)."""
