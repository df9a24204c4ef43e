"""vcc_pybullet"""
