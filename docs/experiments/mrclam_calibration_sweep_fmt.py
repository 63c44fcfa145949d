import json,sys
d=json.load(sys.stdin);h=d.get('health_time') or {};t=sum(h.values()) or 1
p=d.get('position_rmse_m');m=d.get('aligned_landmark_rmse_m')
f=lambda v:'%.3f'%v if isinstance(v,(int,float)) else '-'
print(f(p)+'/'+f(m)+'/%.1f%%'%(100*h.get('lost_s',0)/t)+'/%d'%(d.get('recoveries') or 0))
