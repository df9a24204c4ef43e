"""vcc_fcl"""
