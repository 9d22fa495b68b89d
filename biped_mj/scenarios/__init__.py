"""Built-in sweep files (JSON; package data): ``baseline.json`` is the tracker's baseline suite
(``biped_mj.analysis.robustness.baseline``)."""
