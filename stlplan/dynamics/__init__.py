"""Vehicle models: their signatures (states, inputs, parameters) and, later, matrices."""
