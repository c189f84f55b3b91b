"""flexlink_sim: the plant simulator node (plant_sim); the plant is flexlink_control.sim.plant."""
