"""kinetrack.io"""
