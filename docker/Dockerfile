# dem: demd (the gRPC server), demctl and dem-bench in a Debian 12 image.
#
#   docker build -f docker/Dockerfile -t dem .          (from the root of a clone)
#   podman build --isolation chroot --pull=never --format docker -t dem -f docker/Dockerfile .
#
# Stage 1 builds with Debian's packages (scripts/setup.sh) for any x86-64 (-DDEM_SIMD=dispatch:
# the engine for the x86-64 baseline, x86-64-v3 and x86-64-v4, the dynamic loader running the
# highest the host's CPU supports; dem-bench and demd's log name it) and runs the test suite:
# a failing test fails the image build. Stage 2 holds the binaries and
# their runtime libraries only. docker/entrypoint.sh documents the container's settings.

FROM debian:bookworm AS build
ENV DEBIAN_FRONTEND=noninteractive
# The package layer first, so that a source change does not download them again.
COPY scripts/setup.sh /src/scripts/setup.sh
RUN /src/scripts/setup.sh && rm -rf /var/lib/apt/lists/*

COPY . /src
# Build jobs (empty: ninja's default, every core). The code version written into result files
# (git describe) when given: the build context has no .git.
ARG DEM_BUILD_JOBS=
ARG DEM_GIT_REVISION=unknown
RUN cmake -S /src -B /build -G Ninja -DCMAKE_BUILD_TYPE=Release -DDEM_SIMD=dispatch \
          -DCMAKE_INSTALL_PREFIX=/usr/local -DDEM_GIT_REVISION="${DEM_GIT_REVISION}" \
 && cmake --build /build ${DEM_BUILD_JOBS:+-j ${DEM_BUILD_JOBS}}
# The whole suite but the container test itself (it needs podman on the host) and the Slurm
# tests (they start a Slurm cluster's daemons, which an image build cannot): ~3 min.
ARG DEM_TEST_ARGS="-LE container|slurm"
RUN ctest --test-dir /build --output-on-failure --timeout 900 ${DEM_TEST_ARGS}
RUN DESTDIR=/install cmake --install /build --strip

FROM debian:bookworm-slim
ENV DEBIAN_FRONTEND=noninteractive
# The shared libraries demd, demctl and dem-bench load (readelf -d: NEEDED; dpkg -S: package);
# apt brings their own dependencies. The ldd check below fails the build if one is missing.
RUN apt-get update -q \
 && apt-get install -y -q --no-install-recommends \
      libgrpc++1.51 libgrpc29 libprotobuf32 libabsl20220623 \
      libhdf5-103-1 libhdf5-cpp-103-1 libsqlite3-0 libssl3 libgomp1 \
      libspdlog1.10 libfmt9 libtomlplusplus3 \
 && rm -rf /var/lib/apt/lists/* /var/cache/apt/*.bin

COPY --from=build /install/usr/local/ /usr/local/
COPY docker/entrypoint.sh /usr/local/bin/dem-entrypoint
COPY docker/healthcheck.sh /usr/local/bin/dem-healthcheck
RUN chmod 0755 /usr/local/bin/dem-entrypoint /usr/local/bin/dem-healthcheck \
 && if ldd /usr/local/bin/demd /usr/local/bin/demctl /usr/local/bin/dem-bench | grep 'not found'; \
    then echo "runtime libraries missing" >&2; exit 1; fi \
 && demd --version && demctl --version \
 && groupadd --system --gid 10001 dem \
 && useradd --system --uid 10001 --gid 10001 --home-dir /data --no-create-home \
            --shell /usr/sbin/nologin dem \
 && mkdir -p /data && chown 10001:10001 /data && chmod 0750 /data

LABEL org.opencontainers.image.title="dem" \
      org.opencontainers.image.description="DEM simulation service: demd (gRPC) and demctl"
USER 10001:10001
WORKDIR /data
VOLUME /data
EXPOSE 50051
# demctl health: exit 0 when demd reports SERVING (over TLS when the certificate is mounted).
HEALTHCHECK --interval=30s --timeout=5s --start-period=15s --retries=3 CMD ["dem-healthcheck"]
# SIGTERM stops demd cleanly; running jobs resume from their checkpoints at the next start.
STOPSIGNAL SIGTERM
ENTRYPOINT ["dem-entrypoint"]
CMD ["--listen", "0.0.0.0:50051", "--data", "/data"]
