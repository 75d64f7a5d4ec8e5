"""Live missions: the simulated vehicle flown in real time, tasked by a ground station over MAVLink.

:mod:`.vehicle` (the vehicle and its mission, no MAVLink), :mod:`.mission` (mission items and
what they mean), :mod:`.server` (the MAVLink vehicle), :mod:`.link` (addresses, signing keys),
:mod:`.geodesy` (latitude and longitude of NED positions).  Needs ``auvtrack[live]``.
"""
