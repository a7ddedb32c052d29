"""sitl_plant: the identified Blade mQX as a simulated vehicle that speaks MAVLink in real time.

The physics and the emulated motion capture are :mod:`gcs_hybrid.sim` (shared with the lockstep
simulator); this package runs them against the wall clock behind PX4's offboard face.
"""
