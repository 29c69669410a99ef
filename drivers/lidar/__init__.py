"""2D LiDAR backends: the serial framings (lds2d) and the revolution assembler."""
