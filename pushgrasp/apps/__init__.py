"""The command-line apps (``pushgrasp-train``, ``-eval``, ``-calibrate``, ``-plot``, ``-export``,
``make demo``): each types its composed Hydra config once, at its entry (``apps.config``), and
builds its workcell with ``apps.build``."""
