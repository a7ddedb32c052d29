"""sitl_plant: the identified Blade mQX model as a simulated vehicle.

Physics (:mod:`sitl_plant.dynamics`) and emulated motion capture (:mod:`sitl_plant.mocap`).
"""
