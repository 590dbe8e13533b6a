"""dipole"""
