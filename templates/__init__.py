"""Jinja templates of the CalculiX decks (installed as gearwear_ccx.templates)."""
