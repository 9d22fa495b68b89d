"""Closed-loop simulation in MuJoCo: the rules of a run (``rules``), the one stepping loop
(``loop``) and runs with their logs (``rollout``)."""
