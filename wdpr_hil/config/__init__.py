"""Rig, gain, trajectory, acceptance and campaign files: typed schemas loaded with
Drake's ``yaml_load_typed``; errors name the file and the field."""
