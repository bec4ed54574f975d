"""hal/real"""
