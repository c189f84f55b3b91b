"""Simulation: the plant, the closed-loop runners (the object loop the nodes run and the fused
loop), Monte Carlo, the local or Dask work pool, and ``loader.Setup`` (files to a runnable
loop).
"""
