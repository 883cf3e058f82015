# gearwear-ccx: Debian-based Python image with CalculiX from apt.
FROM python:3.11-slim-bookworm

# calculix-ccx: the solver, pinned to the version the tests ran against; the X/GL
# libraries are loaded by the gmsh wheel's libgmsh.so and follow Debian's security updates.
# hadolint ignore=DL3008
RUN apt-get update \
    && apt-get install -y --no-install-recommends \
        calculix-ccx=2.20-1 \
        libglu1-mesa libgl1 libxrender1 libxcursor1 libxfixes3 libxext6 libxft2 \
        libfontconfig1 libxinerama1 libx11-6 libgomp1 \
    && rm -rf /var/lib/apt/lists/*

WORKDIR /opt/gearwear-ccx
COPY pyproject.toml README.md ./
COPY gearwear_ccx ./gearwear_ccx
COPY templates ./templates
COPY cases ./cases
RUN pip install --no-cache-dir . \
    && useradd --uid 1000 --create-home gear
USER 1000
WORKDIR /home/gear
ENTRYPOINT ["gearwear"]
CMD ["--help"]
