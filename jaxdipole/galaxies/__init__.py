"""galaxies"""
