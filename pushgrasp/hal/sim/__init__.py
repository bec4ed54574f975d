"""hal/sim"""
