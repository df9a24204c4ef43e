"""vcc_oracle"""
