# The cell's environment (every obstacle), published latched by state_validity_server on `environment` at start
# and after every successful edit. Nodes that keep their own collision scene mirror it from here.
Header header
uint64 version                # CollisionScene::version(): changes whenever the environment does
EnvironmentObject[] objects
AttachedObject[] attached     # the objects the arms carry (their poses in their links' frames)
