"""Python plant model of the SINS: truth trajectories, instrument dynamics of eq. (1)-(2),
angle logs for the replay tool, and error evaluation against truth. Independent of the C core."""
