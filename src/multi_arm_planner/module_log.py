"""The paper's logger (IV): each line tagged with the module it came from, to the ROS console and to a file named
after the moment the main script started."""

import os
import threading
import time


class ModuleLog:
    """log("module", "info"|"warn"|"error", text), to the console and to a file in `directory`."""

    def __init__(self, directory, started=None):
        self.path = os.path.join(directory, time.strftime("%Y-%m-%d_%H-%M-%S", time.localtime(started)) + ".log")
        os.makedirs(directory, exist_ok=True)
        self._file = open(self.path, "a", buffering=1)
        self._lock = threading.Lock()

    def __call__(self, module, level, text):
        import rospy

        line = f"[{module}] {text}"
        {"info": rospy.loginfo, "warn": rospy.logwarn, "error": rospy.logerr}.get(level, rospy.loginfo)(line)
        with self._lock:
            self._file.write(f"{time.strftime('%H:%M:%S')} {level.upper():5} {line}\n")

    def for_module(self, module):
        return lambda level, text: self(module, level, text)
