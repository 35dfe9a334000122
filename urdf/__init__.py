"""The bundled URDF models (data package ``pinfollow.urdf``): ``pinfollow models`` lists them."""
