"""The Hydra configs of the apps (yaml groups and test cases), found as ``pkg://pushgrasp.conf``."""
