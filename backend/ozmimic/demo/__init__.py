"""The demo visitor: a simulated robot with a simulated visitor, started from the console.

A newcomer clicks "Start demo visitor" and sees the whole loop without hardware: a
background thread plays the robot through the real REST API (its own robot token),
asks an `ozmimic.sim` visitor how it reacts to each executed act, and posts what a noisy
recogniser would have heard.
"""

from ozmimic.demo.router import router
from ozmimic.demo.service import DemoRobot, DemoVisitors

__all__ = ["DemoRobot", "DemoVisitors", "router"]
