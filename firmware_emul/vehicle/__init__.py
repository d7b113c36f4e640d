"""Vehicle core of the flight controller: parameter store, flight modes, arming checks, land
detector and failsafes.

Every part is driven by plain values passed in (sensor health flags, estimator outputs, simulated
time in integer microseconds) and returns plain decisions; the firmware's main loop applies them
(mode changes, disarming, STATUSTEXT, system_status). Nothing here reads a clock.
"""
