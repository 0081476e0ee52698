"""dynamics: the physics of the load, the quad-rotors, the ropes and the wind (Sections 2, 5)."""
