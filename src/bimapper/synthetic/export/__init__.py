"""The synthetic world written in other datasets' formats: nuScenes v1.0-mini (through the devkit's own
tables and map expansion) and Cam2BEV 1_FRLR. They live with the synthetic world, so the nuScenes and
Cam2BEV adapters depend only on their devkits and the core."""
