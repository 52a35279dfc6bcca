"""kinetrack.commands"""
