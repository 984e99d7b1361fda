# A PBT population as a Kubernetes Indexed Job: one pod = one member (JOB_COMPLETION_INDEX = K),
# all mounting the same ReadWriteMany volume as the workspace. A pod that is evicted or fails is
# retried (backoffLimitPerIndex) and resumes its member's last checkpoint: the command is the same
# for a fresh start and a restart. On pod deletion Kubernetes sends SIGTERM: zoo finishes its
# iteration, checkpoints and exits 143 (within terminationGracePeriodSeconds, 30 s by default), so
# the pod fails and its index is retried (counting toward backoffLimitPerIndex) instead of being
# marked complete.
# A template: unlike scripts/pbt/slurm.sbatch (tests/slurm.rs), no test runs it.
#
#   kubectl apply -f scripts/pbt/k8s-indexed-job.yaml
#   kubectl exec <any pod> -- zoo pbt --report /workspace/pbt   # population table
apiVersion: batch/v1
kind: Job
metadata:
  name: zoo-pbt
spec:
  completionMode: Indexed
  completions: 8          # population size
  parallelism: 8          # members running at the same time
  backoffLimitPerIndex: 5 # restarts per member
  maxFailedIndexes: 2
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: member
          image: zoo:latest   # an image with the `zoo` binary on PATH
          env:
            - name: POPULATION
              value: "8"
            - name: SEED
              value: "1"
          command: ["/bin/sh", "-c"]
          args:
            - >-
              exec zoo train --algo ppo --env bimanual-catch-sa --steps 1000000000
              --seed $((SEED * 1000 + JOB_COMPLETION_INDEX))
              --set pbt.population=$POPULATION
              --pbt-workspace /workspace/pbt --pbt-member $JOB_COMPLETION_INDEX
          resources:
            requests: { cpu: "16", memory: 32Gi }
          volumeMounts:
            - name: workspace
              mountPath: /workspace
      volumes:
        - name: workspace
          persistentVolumeClaim:
            claimName: zoo-pbt-workspace   # ReadWriteMany (NFS, CephFS, EFS, Filestore, ...)
