"""The self-supervised image loss in torch (paper Sec. III-B), the torch refiner, synthetic
rope images, and the client of the C++ refiner."""
