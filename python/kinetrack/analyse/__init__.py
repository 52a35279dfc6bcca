"""kinetrack.analyse"""
