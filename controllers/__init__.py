"""Controllers: the PD plus computed-torque running tracker (``tracker``), its kernels and gains,
and the single-sample model maps it is built on (``fastpath``)."""
