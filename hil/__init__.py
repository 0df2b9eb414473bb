"""Host side of the board: protocol codec, serial link, board API, simulated Uno."""
