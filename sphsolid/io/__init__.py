"""Files: particle frames (VTU + PVD for ParaView), run records, progress lines."""
