"""kinetrack.calibrate"""
