"""pyutils"""
