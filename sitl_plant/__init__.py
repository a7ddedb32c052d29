"""sitl_plant: the identified Blade mQX model as a simulated vehicle (physics, emulated mocap)."""
