"""The scene_loader node: service load_scene (multi_arm_planner/LoadScene) in its namespace. It parses a MoveIt scene
with scene_import and applies it through state_validity_server's apply_environment, which is atomic: a scene that
cannot be imported, or that the server refuses, is answered with success false and the reason, and changes nothing.
The cell frame is the one of the namespace's cell_config parameter."""

import sys

import rospy

from . import cell_config, scene_import
from .srv import ApplyEnvironment, LoadScene, LoadSceneResponse

APPLY_TIMEOUT = 10.0  # s to wait for apply_environment to be offered


class SceneLoader:
    """Answers LoadScene requests. apply(objects, replace) -> the ApplyEnvironment response."""

    def __init__(self, frame, apply):
        self.frame = frame
        self._apply = apply

    def parse(self, request):
        """[SceneObject] of a LoadScene request: the file at `path`, or `text` in `format`."""
        if bool(request.path) == bool(request.text):
            raise scene_import.SceneImportError("give the scene's path or its text (one of them)")
        if request.path:
            return scene_import.load_scene_file(request.path, request.format, self.frame)
        if not request.format:
            raise scene_import.SceneImportError("a scene given as text needs its format: scene or planning_scene")
        return scene_import.parse_text(request.text, request.format, self.frame)

    def load(self, request):
        try:
            objects = self.parse(request)
        except scene_import.SceneImportError as e:
            return LoadSceneResponse(success=False, error=str(e))
        try:
            answer = self._apply(scene_import.to_messages(objects), request.replace)
        except (rospy.ROSException, rospy.ServiceException) as e:
            return LoadSceneResponse(success=False, error=f"apply_environment: {e}")
        return LoadSceneResponse(success=answer.success, error=answer.error, objects=answer.objects)


def main():
    rospy.init_node("scene_loader")
    if not rospy.has_param("cell_config"):
        sys.exit(f"scene_loader: parameter {rospy.resolve_name('cell_config')} (the cell configuration's YAML text) "
                 "is needed")
    try:
        frame = cell_config.parse(rospy.get_param("cell_config"))["frame"]
    except cell_config.CellConfigError as e:
        sys.exit(f"scene_loader: parameter {rospy.resolve_name('cell_config')}: {e}")
    proxy = rospy.ServiceProxy("apply_environment", ApplyEnvironment)

    def apply(objects, replace):
        rospy.wait_for_service(proxy.resolved_name, timeout=APPLY_TIMEOUT)
        return proxy(objects=objects, replace=replace)

    loader = SceneLoader(frame, apply)
    rospy.Service("load_scene", LoadScene, loader.load)
    rospy.loginfo(f"scene_loader: {rospy.resolve_name('load_scene')} ready (cell frame {frame!r})")
    rospy.spin()
