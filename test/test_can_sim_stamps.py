"""The CAN simulator's frames of one step carry one instant (the sample's) on sim_node's
virtual bus, as a bus that timestamps in hardware gives: sent one by one, they were stamped
as sent, and a thread switch in between put a colour cycle many ms behind the encoder sample
of the same instant (the bridge stamps readings with the frames' timestamps)."""
import threading
import time
import uuid

import can
from cable_vernier.can.codec import CanCodec
from cable_vernier.can.devices import simulated_winch
from cable_vernier.can.sim_node import release_devices, shared_devices
from cable_vernier.config_file import load_config
from cable_vernier.core.simulator import SimScenario

CONFIG = load_config('paper29')


def test_every_frame_of_a_step_carries_the_steps_instant():
    channel = f'stamps-{uuid.uuid4()}'
    key = ('virtual', channel, '', '', 'dbc')
    listener = can.Bus(interface='virtual', channel=channel)
    devices = shared_devices(key)
    try:
        winch = devices.add(simulated_winch(3, CONFIG, SimScenario.from_mapping(
            {'initial_length': 20.0}, CONFIG)))
        codec = CanCodec()
        # a busy thread wanting the GIL while the frames go out, as the bridge's reader does
        stop = threading.Event()

        def spin():
            while not stop.is_set():
                sum(range(1000))
        busy = threading.Thread(target=spin)
        busy.start()
        try:
            steps = []
            for _ in range(30):
                before = time.time()
                devices.step_winch(winch, 0.01)
                steps.append((before, time.time()))
        finally:
            stop.set()
            busy.join()
        frames = []
        while (message := listener.recv(0.0)) is not None:
            frames.append(message)
        encoder_id = codec.arbitration_id('EncoderPosition', 3)
        starts = [k for k, m in enumerate(frames) if m.arbitration_id == encoder_id]
        assert len(starts) == 30
        for n, (k, (before, after)) in enumerate(zip(starts, steps)):
            end = starts[n + 1] if n + 1 < len(starts) else len(frames)
            step = frames[k:end]              # the encoder frame, six colour frames (heartbeats)
            assert len(step) >= 1 + CONFIG.mast.sensors
            assert {m.timestamp for m in step} == {step[0].timestamp}
            assert before <= step[0].timestamp <= after
    finally:
        release_devices(key, 3)
        listener.shutdown()
