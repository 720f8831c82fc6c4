"""dualcrane: physics core of the planar dual-crane system (Leban 2008).

The core modules (geometry, plant, ik, actuators, ship, metrics, reference) depend on
numpy and scipy only; they never import pythonfmu or fmpy.
"""

__version__ = "0.1.0"
