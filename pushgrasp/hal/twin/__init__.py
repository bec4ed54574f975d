"""``robot=twin``: the real adapters (``hal/real``) driving the MuJoCo cell (``hal/sim``)."""
