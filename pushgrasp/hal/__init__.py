"""The hardware layer: the device contract (``interfaces``) and its backends, the MuJoCo cell
(``sim``), the real UR5 + RG2 + D435 (``real``) and the digital twin (``twin``)."""
