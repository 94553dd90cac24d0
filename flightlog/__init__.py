"""flightlog: every session's memory. Recording a robot's Zenoh keys to MCAP, replaying a log
as a robot side, and reviewing it as one offline HTML page.

Format: one MCAP channel per key (topic = the full key, e.g. ``hopper/salto/state``), a JSON
Schema per message type generated from robot_link's catalogue, JSON messages (the catalogue's
JSON form); log time = receive time, publish time = the message's own time.
"""
