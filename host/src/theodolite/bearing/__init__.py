"""Mona IR bearing system: the board client, datasets, the bearing model and kernel, calibration,
evaluation, EEPROM images and the paper's figures."""
