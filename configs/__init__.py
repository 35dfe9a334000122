"""The bundled configs (data package ``pinfollow.configs``): ``pinfollow configs`` lists them."""
