"""The stlplan grammars (formula.lark, mission.lark), shipped as package data."""
