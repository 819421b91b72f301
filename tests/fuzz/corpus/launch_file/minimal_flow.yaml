processes: [{components: [{type: demo_source}]}]
