"""The fixed-step co-simulation runtime (installed as ``zerog_fmu.runtime``).

Needs only fmpy, numpy and pyyaml, so that it deploys alone to the lab PC.
"""
