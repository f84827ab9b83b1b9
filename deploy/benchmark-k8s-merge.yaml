# The merge of the shards written by deploy/benchmark-k8s.yaml (docs/benchmark.md); run it once
# job/vsj-benchmark is complete. It refuses a missing, repeated or unfinished shard.
apiVersion: batch/v1
kind: Job
metadata:
  name: vsj-benchmark-merge
spec:
  backoffLimit: 0
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: merge
          image: vsj-cosim:latest
          workingDir: /vsj-cosim
          command: ["/bin/sh", "-c"]
          args:
            - >-
              exec target/release/orchestrator merge $(for i in $(seq 0 7); do echo /results/shard-$i; done)
              --out /results/merged
          volumeMounts:
            - { name: results, mountPath: /results }
      volumes:
        - name: results
          persistentVolumeClaim:
            claimName: vsj-benchmark-results
