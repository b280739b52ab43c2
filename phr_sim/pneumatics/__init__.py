"""Pneumatics (Sec. 2): the ISO 6358 flow law, chamber models, valve schedules and programs, the
supply (bottle, regulators, gas per stroke, range).
"""
