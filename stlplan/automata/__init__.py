"""Timed automata, MITL translation, grid abstraction, product and least-time search."""
