"""The digital twin (``robot=twin``): the fake UR controller of ``hal.fake`` with the MuJoCo
cell of ``hal.sim`` as its plant, driven by the real adapters of ``hal.real`` over loopback.

The only room that joins ``hal.fake`` and ``hal.sim``. ``TwinCell(TwinConfig(...), seed)``
builds it (``hal.twin.cell``); importing this package imports no MuJoCo.
"""
