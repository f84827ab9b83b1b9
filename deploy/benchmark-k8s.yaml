# The held-out benchmark as a Kubernetes Indexed Job (docs/benchmark.md): one pod per shard,
# JOB_COMPLETION_INDEX = I of --shard I/N, all writing to one ReadWriteMany volume; then a second
# Job merges. A pod that fails is restarted by the Job and resumes its shard (it skips every run
# it has recorded).
#
#   kubectl apply -f deploy/benchmark-k8s.yaml               # the shards
#   kubectl wait --for=condition=complete job/vsj-benchmark --timeout=2h
#   kubectl apply -f deploy/benchmark-k8s-merge.yaml         # the merge
#
# The image is any image holding the checkout with its built binaries and the FMU, e.g. built
# from the repository with `cargo build --release -p orchestrator -p controller-svc && cargo xtask
# fmu`; the working directory is the checkout.
apiVersion: batch/v1
kind: Job
metadata:
  name: vsj-benchmark
spec:
  completionMode: Indexed
  completions: 8          # N shards
  parallelism: 8
  backoffLimitPerIndex: 3
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: shard
          image: vsj-cosim:latest
          workingDir: /vsj-cosim
          env:
            - name: SHARDS
              value: "8"  # = completions
          command: ["/bin/sh", "-c"]
          args:
            - >-
              exec target/release/orchestrator benchmark benchmarks/held-out.toml
              --shard "${JOB_COMPLETION_INDEX}/${SHARDS}" --workers 4
              --out "/results/shard-${JOB_COMPLETION_INDEX}"
          resources:
            requests: { cpu: "4", memory: 2Gi }
            limits: { cpu: "4", memory: 2Gi }
          volumeMounts:
            - { name: results, mountPath: /results }
      volumes:
        - name: results
          persistentVolumeClaim:
            claimName: vsj-benchmark-results   # ReadWriteMany
